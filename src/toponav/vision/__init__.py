"""Vision: camera models, local features, vocabularies, global descriptors, retrieval, geometric verification.

- :mod:`~toponav.vision.camera_model`: pixel <-> (bearing, elevation) for the panorama and the pinhole ring;
- :mod:`~toponav.vision.features`: ORB / SIFT with bearing and apparent angular size; ratio-test, one-to-one matching;
- :mod:`~toponav.vision.vocabulary`, :mod:`~toponav.vision.bow`, :mod:`~toponav.vision.vlad`,
  :mod:`~toponav.vision.fourier`: visual words, tf-idf bag of words with an inverted index, VLAD with PCA
  whitening, the Fourier signature of a panorama;
- :mod:`~toponav.vision.retrieval`: dense-vector databases (add, top-k query, save/load);
- :mod:`~toponav.vision.geometry`: 2-point RANSAC for a 2D similarity;
- :mod:`~toponav.vision.evaluation`: top-1 place-recognition accuracy of the descriptors.
"""

from toponav.vision.bow import BowDatabase
from toponav.vision.camera_model import CameraGeometry, CylindricalCamera, PinholeRing, camera_model
from toponav.vision.evaluation import QuerySet, RetrievalConfig, RetrievalResult, evaluate_retrieval
from toponav.vision.features import FeatureConfig, FeatureExtractor, Features, Matches, extract, match
from toponav.vision.fourier import FourierConfig, fourier_shift, fourier_signature, shift_to_rotation
from toponav.vision.geometry import RansacConfig, Similarity, ransac_similarity
from toponav.vision.retrieval import QueryResult, VectorDatabase, top1_accuracy, top_k
from toponav.vision.vlad import PcaWhitening, VladEncoder, vlad
from toponav.vision.vocabulary import Vocabulary

__all__ = [
    "BowDatabase",
    "CameraGeometry",
    "CylindricalCamera",
    "FeatureConfig",
    "FeatureExtractor",
    "Features",
    "FourierConfig",
    "Matches",
    "PcaWhitening",
    "PinholeRing",
    "QueryResult",
    "QuerySet",
    "RansacConfig",
    "RetrievalConfig",
    "RetrievalResult",
    "Similarity",
    "VectorDatabase",
    "VladEncoder",
    "Vocabulary",
    "camera_model",
    "evaluate_retrieval",
    "extract",
    "fourier_shift",
    "fourier_signature",
    "match",
    "ransac_similarity",
    "shift_to_rotation",
    "top1_accuracy",
    "top_k",
    "vlad",
]
