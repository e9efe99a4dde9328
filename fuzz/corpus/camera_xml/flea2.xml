<?xml version="1.0"?>
<opencv_storage>
<image_width>1288</image_width>
<image_height>964</image_height>
<camera_matrix type_id="opencv-matrix">
  <rows>3</rows>
  <cols>3</cols>
  <dt>d</dt>
  <data>
    1.4e3 0e0 6.437e2 0e0 1.398e3 4.812e2 0e0 0e0 1e0</data></camera_matrix>
<distortion_coefficients type_id="opencv-matrix">
  <rows>5</rows>
  <cols>1</cols>
  <dt>d</dt>
  <data>
    -1.2e-1 5e-2 6e-4 -4e-4 0e0</data></distortion_coefficients>
</opencv_storage>
