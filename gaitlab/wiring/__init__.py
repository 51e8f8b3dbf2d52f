"""The wiring that starts things: a database, a dispatcher, a coordinator driving one run.

Library code (the CLI, the reproduction, bench/, the tests) builds its parts here, so no
one imports them from a command module.
"""
