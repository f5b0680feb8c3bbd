"""One run of the robot (the episode) and one parameter point's runs (the experiment), on any backend."""
