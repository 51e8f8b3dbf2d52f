"""The `gaitlab` command line (top floor): one module per command group, nothing imports it."""
