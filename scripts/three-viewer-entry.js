// The three.js names the viewer page uses (scripts/build_three_bundle.sh bundles them into one script).
export { WebGLRenderer, Scene, PerspectiveCamera, Color, Vector3, Quaternion, Group, Mesh, MeshLambertMaterial,
  BoxGeometry, CylinderGeometry, SphereGeometry, BufferGeometry, BufferAttribute, AxesHelper, GridHelper,
  HemisphereLight, DirectionalLight, REVISION } from 'three';
export { OrbitControls } from 'three/examples/jsm/controls/OrbitControls.js';
