"""Stateless RQ job functions that evaluate pairs in fresh PyBullet worlds."""
