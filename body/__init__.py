"""The creature's layout that genomes, target arrays and the API agree on (a leaf: no imports)."""
