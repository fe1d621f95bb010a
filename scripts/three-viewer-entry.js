// The three.js names the viewer page uses (scripts/build_three_bundle.sh bundles them into one script).
export { WebGLRenderer, Scene, PerspectiveCamera, Color, Vector3, Quaternion, Matrix4, Object3D, Group,
  Mesh, MeshStandardMaterial, MeshBasicMaterial, LineBasicMaterial, BoxGeometry, CylinderGeometry, SphereGeometry,
  BufferGeometry, BufferAttribute, Float32BufferAttribute, AxesHelper, GridHelper, AmbientLight, DirectionalLight,
  HemisphereLight, Line, LineSegments, DoubleSide, Box3, Sphere, REVISION } from 'three';
export { OrbitControls } from 'three/examples/jsm/controls/OrbitControls.js';
