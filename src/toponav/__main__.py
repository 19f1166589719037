import sys

from toponav.cli.main import main

sys.exit(main())
