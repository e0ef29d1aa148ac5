// The gallery at /: a card per model and per scene, and uploads by picker or drop. Everything comes from the
// REST API (docs/api.md); no OBJ is ever read in the browser.
import { Gallery, sceneCard } from './gallery-cards.js';
import { UploadPanel } from './gallery-upload.js';

const $ = (id) => document.getElementById(id);

const gallery = new Gallery({
  list: $('models'),
  more: $('more'),
  total: $('models-total'),
  empty: $('models-empty'),
  error: $('models-error'),
});
new UploadPanel(document, { onModel: (model) => gallery.prepend(model) });
gallery.loadNext();
// Scenes and boards (POST /api/scenes, /api/boards): shown once there is one.
const scenes = new Gallery({
  list: $('scenes'),
  more: $('scenes-more'),
  total: $('scenes-total'),
  error: $('scenes-error'),
  section: $('scenes-section'),
  url: '/api/scenes',
  key: 'scenes',
  card: sceneCard,
});
scenes.loadNext();
