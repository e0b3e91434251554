"""Robot side: pymunk world, sonar ring, force generation, automaton. Imports common only."""
