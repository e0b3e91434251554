"""A person at the master: the keyboard's dead-man rule, the gamepad, recorded and replayed
input. Imports the foundation (telehaptic/*.py) and below."""
