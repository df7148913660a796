"""Sub-commands of the ``gameplay`` CLI, one module each."""
