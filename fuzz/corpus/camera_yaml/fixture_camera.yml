%YAML:1.0
---
image_width: 640
image_height: 480
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 1.05e3, 0e0, 3.195e2, 0e0, 1.05e3, 2.395e2, 0e0, 0e0, 1e0 ]
distortion_coefficients: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ 0e0, 0e0, 0e0, 0e0, 0e0 ]
