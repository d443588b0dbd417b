"""The command-line front-ends: the top of the stack.

Every ``swarmgcs`` subcommand's argument parsing and terminal output lives here (``apps.cli`` is
the dispatcher, the ``swarmgcs`` entry point). A module here may import any package below it
(``scenarios``, ``gcs``, ``vr_input``, ``vehicles``, ``px4_contract``); no package imports
``apps`` (tests/unit/test_import_rules.py, docs/architecture.md). What other modules call (a
scenario run, ``scenarios.run.execute``; a vehicle fleet, ``vehicles.launcher``) stays below.
"""
