import sys

from moto_vib_ros.cli import main

sys.exit(main())
