"""Vision: camera calibration, bounded-time chessboard detection, PnP and the ``detect`` stage.

Pure NumPy/OpenCV; nothing here imports ``bpy``.
"""
