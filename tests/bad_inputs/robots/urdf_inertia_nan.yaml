system: urdf
urdf: urdf/inertia_nan.urdf
dt: 0.1
state: [q, dq]
controls: {tau: {low: -1, high: 1}}
init: {low: [0, 0], high: [0.1, 0]}
signals:
  p: {map: link_position, link: a}
