"""Operator side: wheel, operator models, wave encoder, force decoder. Imports common only."""
