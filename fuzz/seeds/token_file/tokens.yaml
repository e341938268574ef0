tokens:
  - name: render-node-1
    role: viewer
    sha256: 5e884898da28047151d0e56f8dc6292773603d0d6aabbdd62a11ef721d1542d8
  - name: microscope-pc
    role: operator
    sha256: 9b74c9897bac770ffc029102a200c5de0b1f3d7bc7c2e1d1ad2c4e1e3a0b1f3c
