"""The layout's rules, read from the source (ast, nothing imported): algorithms and evaluation never import
rclpy, the shared layers never name a system, and the package has no import circles."""
import ast
from pathlib import Path

PKG = Path(__file__).resolve().parents[1] / 'dob_control_ros'
ROS_FREE = ('models', 'observers', 'controllers', 'evaluation', 'bag', 'runner')
SYSTEM_BLIND = ('evaluation', 'runner', 'bag', 'nodes', 'models', 'observers', 'controllers')


def module_name(path):
    rel = path.relative_to(PKG.parent).with_suffix('')
    parts = rel.parts[:-1] if rel.name == '__init__' else rel.parts
    return '.'.join(parts)


def imports(path):
    """Absolute names of every module imported anywhere in the file (function-level imports included)."""
    tree = ast.parse(path.read_text())
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.add(node.module)
            out.update(f'{node.module}.{a.name}' for a in node.names)
    return out


MODULES = {module_name(p): p for p in PKG.rglob('*.py')}


def test_algorithms_evaluation_bag_and_runner_never_import_rclpy():
    offenders = []
    for name, path in MODULES.items():
        layer = name.split('.')[1] if '.' in name else ''
        if layer in ROS_FREE and any(i == 'rclpy' or i.startswith(('rclpy.', 'rcl_interfaces')) for i in imports(path)):
            offenders.append(name)
    # the systems' schema, interface, checks and plots modules are ROS-free too (the nodes are not)
    for name, path in MODULES.items():
        if name.startswith('dob_control_ros.systems.') and name.rsplit('.', 1)[-1] in (
                'schema', 'interface', 'checks', 'plots', 'suite', 'observer_replay'):
            if any(i == 'rclpy' or i.startswith('rclpy.') for i in imports(path)):
                offenders.append(name)
    assert not offenders, offenders


def test_shared_layers_find_systems_through_the_registry_only():
    offenders = {name: sorted(i for i in imports(path) if i.startswith('dob_control_ros.systems.'))
                 for name, path in MODULES.items()
                 if (name.split('.')[1] if '.' in name else '') in SYSTEM_BLIND}
    assert not {k: v for k, v in offenders.items() if v}


def test_no_import_circles():
    graph = {name: {i for i in imports(path) if i in MODULES and i != name} for name, path in MODULES.items()}
    # a package's __init__ re-exporting its own submodules is not a circle of the design
    for name in graph:
        graph[name] = {d for d in graph[name] if not (MODULES[name].name == '__init__.py' and d.startswith(name + '.'))}
    circles, state = [], {}

    def visit(n, stack):
        state[n] = 1
        stack.append(n)
        for d in sorted(graph[n]):
            if state.get(d) == 1:
                circles.append(stack[stack.index(d):] + [d])
            elif d not in state:
                visit(d, stack)
        stack.pop()
        state[n] = 2

    for n in sorted(graph):
        if n not in state:
            visit(n, [])
    assert not circles, circles
