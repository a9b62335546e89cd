"""Perception from pixels (OpenCV): colour ranges, block blobs, hover gestures, user side, block in hand."""
