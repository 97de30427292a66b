"""Diagram builders (robots, the shared closed loop, scenarios and loops, replay), the
bench runners (`benches`), the demo (`demo`) and the robogp command line."""
