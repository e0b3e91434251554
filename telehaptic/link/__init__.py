"""The link between the two roles: the Zenoh session with its key expressions and frames in
and out, what each side announces when they meet, endpoints, how long a start may take, and
the certificates of a secured session. Imports the foundation (telehaptic/*.py) and below."""
