"""Fixtures for every test. Shared helpers live in ``tests/fakes/``: hand-made worlds and
frontiers (``fakes.worlds``), a scripted robot (``fakes.robot``), fake VLM servers
(``fakes.servers``), decision contexts (``fakes.vlmctx``) and environment hygiene (``fakes.env``)."""

from fakes.env import clean_env  # noqa: F401  (autouse: no provider key from the shell in any test)
