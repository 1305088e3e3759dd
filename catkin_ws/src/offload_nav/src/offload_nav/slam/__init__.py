"""Grid SLAM (the MRPT core behind ``grid_slam``), its accuracy metric and real-log input (CARMEN logs)."""
