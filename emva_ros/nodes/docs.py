"""Print msg_docs/parameters.md from the nodes' parameter specs (the single source).

    python -m emva_ros.nodes.docs > msg_docs/parameters.md
"""
from __future__ import annotations

from emva_ros.nodes.controller_node import ControllerNode
from emva_ros.nodes.logger_node import LoggerNode
from emva_ros.nodes.plant_node import PlantNode
from emva_ros.nodes.reference_node import ReferenceNode

NODES = (('plant', PlantNode), ('reference', ReferenceNode), ('controller', ControllerNode),
         ('logger', LoggerNode))
HEAD = """# Node parameters

Generated from the nodes' parameter specs (`python -m emva_ros.nodes.docs`). A set
outside the allowed values is refused with a reason naming the parameter; read-only
ones can only be given at start-up (`--ros-args -p name:=value` or a params file).
All nodes also take `use_sim_time` (in the bench: true, but false for the plant, the
clock's source).
"""


def markdown() -> str:
    """The parameters of every node as Markdown tables."""
    out = [HEAD]
    for name, cls in NODES:
        out += [f'## {name}\n', '| parameter | default | unit | allowed | description |',
                '|---|---|---|---|---|']
        for p in cls.PARAMS:
            allowed = ', '.join(p.choices) if p.choices else (
                f'{p.lo} .. {p.hi}' if p.lo is not None else '')
            ro = ' (read-only)' if p.read_only else ''
            out.append(f'| `{p.name}` | `{p.default}` | {p.unit} | {allowed} | '
                       f'{p.description}{ro} |')
        out.append('')
    return '\n'.join(out) + '\n'


if __name__ == '__main__':
    print(markdown(), end='')
