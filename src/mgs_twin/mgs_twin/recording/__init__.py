"""Recording, replay and re-running of bags (the ROS side; the bag library is mgs_twin.bag)."""
