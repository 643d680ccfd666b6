"""Tests of pocketnav.sim (a package, so that module names such as test_replica may repeat across
the mirrored folders)."""
