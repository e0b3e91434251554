"""The link: DelayLine on virtual time and the TCP/UDP relay. Imports common only."""
