"""Scenario files: finding them, merging a scenario over its base files, listing them.

A scenario is a ROS 2 parameter file (``node_name: ros__parameters: ...``) with a ``scenario_runner`` section;
``base:`` names the file it overlays (resolved beside the scenario file)."""
import copy
import os
from pathlib import Path

import yaml

from dob_control_ros.runner.validation import ScenarioError, nearest, validate_file, validate_merged

PACKAGE = 'dob_control_ros'
RUNNER_SECTION = 'scenario_runner'


def config_dir() -> Path:
    here = Path(__file__).resolve().parents[2] / 'config'
    if here.is_dir():
        return here
    from ament_index_python.packages import get_package_share_directory
    return Path(get_package_share_directory(PACKAGE)) / 'config'


def repo_bags_dir() -> Path:
    return Path(os.environ.get('DOB_BAGS_DIR', Path(__file__).resolve().parents[2] / 'bags'))


def deep_merge(base, over):
    out = copy.deepcopy(base)
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = deep_merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


def scenario_path(name) -> Path:
    p = Path(name)
    if p.suffix == '.yaml' and p.is_file():
        return p
    p = config_dir() / f'{name}.yaml'
    if not p.is_file():
        known = [q.stem for q in config_dir().glob('*.yaml')]
        raise ScenarioError(f'unknown scenario {name!r}: no {p}{nearest(name, known)}; `list` shows the scenarios')
    return p


def _read(path):
    try:
        with open(path) as f:
            data = yaml.safe_load(f) or {}
    except yaml.YAMLError as exc:
        raise ScenarioError(f'{path}: not valid YAML: {exc}') from None
    if not isinstance(data, dict):
        raise ScenarioError(f'{path}: not a ROS 2 parameter file (top level is not a map)')
    return data


def base_path(path, base_name):
    """A `base:` file: beside the file that names it, else in config/."""
    for candidate in (Path(path).parent / base_name, config_dir() / base_name):
        if candidate.is_file():
            return candidate
    raise ScenarioError(f"{path}: {RUNNER_SECTION}.base: '{base_name}' is neither beside it "
                        f"({Path(path).parent / base_name}) nor in {config_dir()}")


def _chain(path, data, depth=0):
    """[(path, data)] of the file and its bases, innermost base first."""
    base_name = (data.get(RUNNER_SECTION) or {}).get('ros__parameters', {}).get('base')
    if not base_name:
        return [(path, data)]
    if depth > 10:
        raise ScenarioError(f'{path}: more than 10 nested base files (a cycle?)')
    bp = base_path(path, base_name)
    return _chain(bp, _read(bp), depth + 1) + [(path, data)]


def load_scenario(name, validate=True):
    """Effective parameters: the chain of base files overlaid by the scenario file, validated against the
    registry (validation.py) before anything starts. A base's comparisons are its own: not inherited."""
    path = scenario_path(name)
    scen = _read(path)
    if (scen.get(RUNNER_SECTION) or {}).get('ros__parameters') is None:
        raise ScenarioError(f'{path}: missing {RUNNER_SECTION}: ros__parameters: section')
    chain = _chain(path, scen)
    params = {}
    for i, (_, data) in enumerate(chain):
        params = deep_merge(params, data)
        if i < len(chain) - 1:
            params.get(RUNNER_SECTION, {}).get('ros__parameters', {}).pop('compare', None)
    params[RUNNER_SECTION]['ros__parameters']['scenario'] = path.stem
    for dst, src in ((params[RUNNER_SECTION]['ros__parameters'].get('share_sections') or {}).items()
                     if isinstance(params[RUNNER_SECTION]['ros__parameters'].get('share_sections'), dict) else ()):
        if src in params and isinstance(params[src], dict):
            params[dst] = deep_merge(params[src], params.get(dst) or {})
    if validate:
        kind = validate_merged(params, str(path))
        for p, data in chain:
            validate_file(data, str(p), kind)
    return params


def list_scenarios():
    out = []
    for p in sorted(config_dir().glob('*.yaml')):
        with open(p) as f:
            d = yaml.safe_load(f) or {}
        r = d.get(RUNNER_SECTION, {}).get('ros__parameters', {})
        # A scenario names its base; the base files themselves are not runs, nor are intermediate bases
        # (abstract: true), which hold what several scenarios share.
        if 'base' in r and not r.get('abstract', False):
            out.append((p.stem, r.get('description', '')))
    return out


def sim_duration_nodes(params):
    """The node sections with a simulated duration (plants with sim_duration_s > 0): the run ends once they all
    reached it (duration_s is then the wall-clock cap)."""
    return [n for n, sec in params.items() if n != RUNNER_SECTION and isinstance(sec, dict)
            and float((sec.get('ros__parameters') or {}).get('sim_duration_s', 0.0) or 0.0) > 0.0]
