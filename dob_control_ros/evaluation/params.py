"""Reading a run's parameters: nested YAML maps and dotted ROS parameter names, one node's section."""


def flatten_dotted(d, prefix='', out=None):
    """Nested maps -> one map with dotted keys ({'a': {'b': 1}} -> {'a.b': 1}), into ``out`` if given."""
    out = {} if out is None else out
    for k, v in (d or {}).items():
        key = f'{prefix}.{k}' if prefix else str(k)
        if isinstance(v, dict):
            flatten_dotted(v, key, out)
        else:
            out[key] = v
    return out


def expand_dotted(d):
    """Nested YAML maps and dotted ROS parameter names, both as nested dicts."""
    out = {}
    for key, value in (d or {}).items():
        if isinstance(value, dict):
            value = expand_dotted(value)
        parts = str(key).split('.')
        cur = out
        for p in parts[:-1]:
            cur = cur.setdefault(p, {})
        if isinstance(value, dict) and isinstance(cur.get(parts[-1]), dict):
            cur[parts[-1]].update(value)
        else:
            cur[parts[-1]] = value
    return out


def node_params(params, node):
    """The ros__parameters of ``node`` (matches 'node', '/node', '/ns/node'), nested."""
    for key, value in (params or {}).items():
        if str(key).strip('/').split('/')[-1] == node and isinstance(value, dict):
            return expand_dotted(value.get('ros__parameters', {}) or {})
    return {}


def flat_params(params, node, declared):
    """A node's effective parameters: declared defaults overlaid with the run's params.yaml values,
    with nested maps flattened to dotted names (what declare_parameters returns in the node)."""
    return flatten_dotted(node_params(params, node), out={p.name: p.default for p in declared})


def get_path(d, dotted, default=None):
    cur = d
    for p in dotted.split('.'):
        if not isinstance(cur, dict) or p not in cur:
            return default
        cur = cur[p]
    return cur


def parse_float(value):
    """A status value -> float. Accepts repr(float) (the contract) and numpy's repr
    'np.float64(x)', so a node that forgot float() still replays exactly. Raises ValueError."""
    text = str(value).strip()
    if text.startswith('np.float') and text.endswith(')'):
        text = text[text.index('(') + 1:-1]
    return float(text)


def system_of(params):
    """The scenario kind a run was (scenario_runner.system; 'wmr' when absent, as in the first recordings)."""
    return str(node_params(params, 'scenario_runner').get('system', 'wmr'))
