"""The ``forage`` command: the top of the tree, imported by nothing."""
