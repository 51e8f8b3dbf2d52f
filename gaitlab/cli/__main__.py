"""`python -m gaitlab.cli`: the same command line as the `gaitlab` script."""

from gaitlab.cli.main import main

main()
