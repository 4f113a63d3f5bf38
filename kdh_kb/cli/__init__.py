"""The ``kdh-plan`` command: one thin module per sub-command (parse, build the document, print)."""
