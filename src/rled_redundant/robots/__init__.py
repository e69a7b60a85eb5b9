"""The generated arms shipped by name: the output of urdf.planar_arm_urdf (tests check it)."""
