%YAML:1.0
---
image_width: 1288
image_height: 964
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 1.4e3, 0e0, 6.437e2, 0e0, 1.398e3, 4.812e2, 0e0, 0e0, 1e0 ]
distortion_coefficients: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ -1.2e-1, 5e-2, 6e-4, -4e-4, 0e0 ]
