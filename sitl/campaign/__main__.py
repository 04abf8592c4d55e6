import sys

from sitl.campaign.cli import main

sys.exit(main())
