"""`python -m pipeline …` is `ppclmp …`."""
import sys

from pipeline._entry import main

sys.exit(main())
