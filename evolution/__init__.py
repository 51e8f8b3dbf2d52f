"""The co-evolution engine: GP leg programs (EA-f), leg synchronisation (EA-s), their links."""
