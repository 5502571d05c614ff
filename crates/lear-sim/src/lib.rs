//! Synthetic worlds: ray-cast renderer, ESIM event simulator, LiDAR simulator, M3ED writer
#![warn(missing_docs)]
