// The gallery at /: a card per model and uploads by picker or drop. Everything comes from the
// REST API (docs/api.md); no OBJ is ever read in the browser.
import { Gallery } from './gallery-cards.js';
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
