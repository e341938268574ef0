#!/usr/bin/env python3
"""Draws docs/images/tissue-mesh.png from scripts/demo.sh's out/volume/tissue.stl (flat-shaded
triangles, painter's order). usage: draw_mesh.py MESH.stl OUT.png"""
import sys, numpy as np, cv2, meshio
m = meshio.read(sys.argv[1]); p = m.points.astype(np.float64); t = m.cells_dict["triangle"]
c = p.mean(axis=0); p = p - c
az, el = np.radians(35), np.radians(-35)
Rz = np.array([[np.cos(az), -np.sin(az), 0], [np.sin(az), np.cos(az), 0], [0, 0, 1]])
Rx = np.array([[1, 0, 0], [0, np.cos(el), -np.sin(el)], [0, np.sin(el), np.cos(el)]])
q = p @ Rz.T @ Rx.T
a, b, cc = q[t[:, 0]], q[t[:, 1]], q[t[:, 2]]
n = np.cross(b - a, cc - a); n /= np.linalg.norm(n, axis=1, keepdims=True) + 1e-12
light = np.array([0.3, -0.4, -0.85]); light /= np.linalg.norm(light)
shade = 0.25 + 0.75 * np.abs(n @ light)
W, H = 640, 420
span = max(q[:, 0].ptp(), q[:, 1].ptp()) * 1.05
s = min(W, H) / span * 1.0
xy = np.stack([q[:, 0] * s + W / 2, q[:, 1] * s + H / 2], axis=1)
depth = (a[:, 2] + b[:, 2] + cc[:, 2]) / 3
order = np.argsort(-depth)
img = np.full((H, W, 3), 255, np.uint8)
tri = np.round(xy[t] * 16).astype(np.int32)
for i in order:
    g = int(255 * shade[i]); col = (int(g * 0.80), int(g * 0.62), int(g * 0.95))
    cv2.fillConvexPoly(img, tri[i], col, lineType=cv2.LINE_8, shift=4)
cv2.imwrite(sys.argv[2], img)
print(len(t), "triangles")
