"""The robot: loading its model (``models``) and its kinematics (``kinematics``)."""
