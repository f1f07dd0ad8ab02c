"""Regenerate the golden bags of the bag tests (run from the repository root).

    . ./env.sh && .venv/bin/python test/data/bags/make_golden.py

* ``live_sqlite3/``: recorded with ``antibacklash bag record`` from the running
  twin node (``golden_config.yaml``: constant stiffness, 200 Hz, real time)
  through DDS in a private ROS domain on localhost, while a probe publishes a
  torque step of 24 N m and a reversal to -24 N m.
* ``offline_sqlite3/``, ``offline_mcap/``: ``scenario.yaml`` run offline by
  :func:`antibacklash_ros.bag.run.simulate_to_bag` (what ``antibacklash
  simulate --scenario ... --bag ...`` does), same configuration.

Regenerate them only when a change of the model is meant to move the results;
the tests then check the new outputs against the closed-form steady DTE.
"""

from __future__ import annotations

import os
import shutil
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parents[1]))  # test/ for bag_support

from bag_support import GOLDEN_CONFIG, SCENARIO, record_live  # noqa: E402

from antibacklash_ros.bag.run import simulate_to_bag  # noqa: E402
from antibacklash_ros.bag.scenario import load_scenario  # noqa: E402
from antibacklash_ros.bag.topics import BagTopics  # noqa: E402
from antibacklash_ros.bag.writer import Storage  # noqa: E402
from antibacklash_ros.config import load_config  # noqa: E402


def main() -> int:
    """Write the golden bags into this directory, replacing the old ones."""
    os.environ.setdefault('ROS_DOMAIN_ID', str(150 + os.getpid() % 80))
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    config = load_config(GOLDEN_CONFIG)
    topics = BagTopics.from_config(config)
    scenario = load_scenario(SCENARIO)
    with tempfile.TemporaryDirectory(dir=HERE) as tmp:
        tmp = Path(tmp)
        for storage in Storage:
            simulate_to_bag(scenario, tmp / f'offline_{storage.value}', config, topics, storage=storage)
        record_live(tmp / 'live_sqlite3', 'sqlite3', log_dir=tmp)
        for name in ('offline_sqlite3', 'offline_mcap', 'live_sqlite3'):
            shutil.rmtree(HERE / name, ignore_errors=True)
            (tmp / name).rename(HERE / name)
            size = sum(f.stat().st_size for f in (HERE / name).iterdir())
            print(f'{HERE / name}: {size / 1024:.0f} KiB')
    return 0


if __name__ == '__main__':
    sys.exit(main())
