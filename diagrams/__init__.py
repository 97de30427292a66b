"""Diagram builders, experiment runners and the robogp command line."""
