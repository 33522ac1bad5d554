"""ROS glue shared by the nodes: message conversion, controller rules, markers, node helpers."""
