"""What a session and an experiment leave: the run summary, the roles' reports merged into
it, and the experiment report's tables. Imports the foundation and below."""
