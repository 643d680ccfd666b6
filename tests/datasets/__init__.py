"""Tests of pocketnav.datasets (a package, so that module names such as test_replica may repeat across
the mirrored folders)."""
