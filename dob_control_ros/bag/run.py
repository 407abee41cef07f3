"""A run folder as the scenario runner writes it: the rosbag2 MCAP bag and the parameter file the nodes ran
with (params.yaml). Reading only; what the messages mean is evaluation/'s and the systems' business."""
import glob
import os


class RunInputError(RuntimeError):
    """A run folder cannot be read (no bag, unreadable bag or params)."""


def read_run(run_dir, topics=None):
    """All messages of the run folder: {topic: [(log_time_ns, msg), ...]} (``reader.read_bag``)."""
    from dob_control_ros.bag.reader import read_bag  # imported late: reader is optional at import
    run_dir = str(run_dir)
    if not os.path.isdir(run_dir):
        raise RunInputError(f'run folder not found: {run_dir}')
    if not glob.glob(os.path.join(run_dir, '*.mcap')):
        raise RunInputError(f'no .mcap file in {run_dir}')
    try:
        return read_bag(run_dir, topics=topics)
    except Exception as exc:  # any decoding problem is "unreadable input"
        raise RunInputError(f'cannot read bag in {run_dir}: {type(exc).__name__}: {exc}') from exc


def load_params(run_dir):
    """params.yaml of the run folder (ROS 2 parameter-file layout), as a dict."""
    import yaml
    path = os.path.join(str(run_dir), 'params.yaml')
    if not os.path.isfile(path):
        raise RunInputError(f'params.yaml not found in {run_dir}')
    try:
        with open(path) as f:
            data = yaml.safe_load(f)
    except Exception as exc:
        raise RunInputError(f'cannot parse {path}: {exc}') from exc
    if not isinstance(data, dict):
        raise RunInputError(f'{path} is not a ROS 2 parameter file (top level is not a map)')
    return data
