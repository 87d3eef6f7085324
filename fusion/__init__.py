"""Filters and estimators between ingest's records and the model: shank kinematics, joint angles,
gait events and the toe-off initial conditions, each with its uncertainty."""
