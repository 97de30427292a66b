"""Shared test fixtures."""

import re

import pytest
import torch


def docstring_ports(system_class) -> tuple[list[str], list[str]]:
    """(input names, output names) listed in a class's ``.. pydrake_system::`` block."""
    doc = system_class.__doc__
    block = doc[doc.index(".. pydrake_system::"):]
    lists = {}
    for kind in ("input_ports", "output_ports"):
        section = re.search(rf"{kind}:\n((?:[ \t]+- \w+\n?)+)", block)
        lists[kind] = re.findall(r"- (\w+)", section.group(1)) if section else []
    return lists["input_ports"], lists["output_ports"]


def declared_ports(system) -> tuple[list[str], list[str]]:
    """(input names, output names) of a Drake system, in declaration order."""
    return ([system.get_input_port(i).get_name() for i in range(system.num_input_ports())],
            [system.get_output_port(i).get_name() for i in range(system.num_output_ports())])


@pytest.fixture
def assert_ports_match_docstring():
    """A check that a block declares exactly the ports its docstring block names, in order."""
    def check(system):
        assert declared_ports(system) == docstring_ports(type(system))
        assert f"name: {type(system).__name__}" in type(system).__doc__
    return check


@pytest.fixture(scope="module")
def one_torch_thread():
    """Small GPs train faster on one thread than on oversubscribed cores."""
    previous = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(previous)
