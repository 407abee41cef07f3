import sys

from dob_control_ros.runner.cli import main

sys.exit(main())
