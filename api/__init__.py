"""HTTP service for gcs: plans, their missions and session logs, and uploads to vehicles."""
