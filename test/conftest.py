import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
# DDS discovery stays on this machine in every test.
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')


def pytest_collection_modifyitems(session, config, items):
    """Run the EL and arm scenario tests last. Measured here: right after their four multi-process runs (~1.5
    cores for two minutes) the seed-000 scenario runs that follow missed their MPC solve-time check
    (p99 146 ms against 50 ms), reproducibly, while alone they pass. Their own assertions are on
    physics with margins, so they are the ones to run on the loaded machine."""
    heavy = ('test_el_scenarios.py', 'test_arm_scenarios.py')   # the 2 kHz arm runs load both cores
    items.sort(key=lambda item: heavy.index(item.fspath.basename) + 1 if item.fspath.basename in heavy else 0)
