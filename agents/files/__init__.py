"""Files: run folders (:mod:`~agents.files.runs`: create, config, command, versions), the
policy file format that runs no code when read (:mod:`~agents.files.safe_io`), loading any run
or shipped agent as a policy (:mod:`~agents.files.policy`, with what loading needs: the
asymmetric actor-critic :mod:`~agents.files.privileged` and the offline actor's files
:mod:`~agents.files.offline_policy`), the CSV logs (:mod:`~agents.files.logs`) and exporting a
run into ``agents/trained/`` (:mod:`~agents.files.export`, ``python -m agents.export``)."""
