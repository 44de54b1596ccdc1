// Entry point of the three.js bundle that trocar inlines into its replay pages.
export {
  WebGLRenderer, Scene, PerspectiveCamera, Color, AmbientLight, DirectionalLight,
  HemisphereLight, Mesh, Group, SphereGeometry, CylinderGeometry, TorusGeometry,
  MeshLambertMaterial, Line, BufferGeometry, Float32BufferAttribute, LineBasicMaterial,
  GridHelper, AxesHelper, Vector3, Quaternion,
} from "three";
export { OrbitControls } from "three/examples/jsm/controls/OrbitControls.js";
