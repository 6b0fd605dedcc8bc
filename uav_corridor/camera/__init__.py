"""Camera ingestion (pure, no rclpy): frame sources, rectification, the MJPEG server."""
