"""ROS 2 layer of cdpr_workspace: node, message conversions, bag recorder, client.

A thin adapter over the pure core (:mod:`cdpr_workspace`); the core never imports
this package.
"""
