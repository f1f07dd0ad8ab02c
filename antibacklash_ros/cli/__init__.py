"""The ``antibacklash`` command line."""
