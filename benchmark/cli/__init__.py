"""`bench`: one home for every command line, one small `add_<command>` per subcommand; each
command imports its implementation only when it runs, so `bench --help` stays cheap.

The top of the import graph: may import everything, and nothing imports it.
"""
