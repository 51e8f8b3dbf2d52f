"""The coordinator: claims runs, drives ask/tell, dispatches evaluations, persists."""
